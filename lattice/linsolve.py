"""Sparse symmetric factorisation that also says whether the matrix is positive definite.

CHOLMOD (scikit-sparse) when it is installed: a supernodal Cholesky with the symbolic
analysis done once per sparsity pattern and reused.  Otherwise SuperLU in symmetric
mode without pivoting, whose U diagonal is the D of an LDLᵀ factorisation, so its
signs give the inertia (Sylvester) — slower, but the same answers.

``DCONE_SPARSE=superlu`` takes the fallback even where CHOLMOD is installed (to time it,
or to rule CHOLMOD out); ``cholmod`` insists on CHOLMOD; ``auto`` (the default) takes
CHOLMOD where it is installed.
"""

from __future__ import annotations

import logging
import os

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .scene import OptionError

log = logging.getLogger(__name__)

#: threads CHOLMOD's factorisations run on: its OpenMP loops and the BLAS of its
#: supernodes (the system OpenBLAS; numpy's own BLAS is left alone by the library and
#: limited too by the project's commands, :func:`lattice.cli.command`); set at the first
#: factorisation; 0 leaves the libraries' own counts (``DCONE_BLAS_THREADS``).  One thread
#: is the default because it is the fastest on the 2-core machine: OpenMP and OpenBLAS
#: threads wait on each other for supernodes this small (half the run's CPU time was
#: spent spinning).  The canonical lattice solve, idle machine: 13.7-14.9 s with the
#: libraries' two threads, 9.6 s with one (the same 42 iterations, tip force to 1e-13).
BLAS_ENV = "DCONE_BLAS_THREADS"


def _threads_from_env() -> tuple[int, str | None]:
    """(threads, the bad value or None): a value that is no whole number >= 0 leaves the
    default, 1, and is refused by :func:`check_environment` when a command starts."""
    raw = os.environ.get(BLAS_ENV, "1")
    try:
        n = int(raw)
    except ValueError:
        return 1, raw
    return (n, None) if n >= 0 else (1, raw)


BLAS_THREADS, _BAD_BLAS_THREADS = _threads_from_env()
_limited = False

#: CHOLMOD's supernodal factorisation (SuiteSparse 5, as Debian ships it) runs its OpenMP
#: loops with ``num_threads(CHOLMOD_OMP_NUM_THREADS)``, a team of 4 compiled into the
#: library, which neither ``omp_set_num_threads`` nor ``OMP_NUM_THREADS`` lowers.  On the
#: 2-core machine that team's wake-ups cost more than the factorisations themselves
#: (580,000 futex calls in one canonical lattice solve; its solver 8.2-8.4 s against
#: 4.8 s with the team capped, the FvK plate 7.5 against 5.3 s, the shell 10.3 against
#: 6.5 s, the same iterates to the bit).  Only ``OMP_THREAD_LIMIT`` caps it, and the
#: OpenMP runtime reads it once, when it is loaded; so it is set here, before CHOLMOD is
#: imported, to :data:`BLAS_THREADS` (child processes inherit it).  A value the user set
#: is kept, and ``DCONE_BLAS_THREADS=0`` sets none.
THREAD_LIMIT_ENV = "OMP_THREAD_LIMIT"


def _openmp_loaded() -> bool | None:
    """Whether an OpenMP runtime is already mapped into this process (None: unknown)."""
    try:
        with open("/proc/self/maps") as f:
            return any("libgomp" in line or "libomp" in line or "libiomp" in line for line in f)
    except OSError:
        return None


if BLAS_THREADS > 0 and THREAD_LIMIT_ENV not in os.environ:
    if _openmp_loaded():     # too late for this process: its runtime has read the environment
        log.info("%s=%d set too late for this process: an OpenMP runtime was loaded before "
                 "lattice (import lattice first, or set %s yourself)", THREAD_LIMIT_ENV, BLAS_THREADS,
                 THREAD_LIMIT_ENV)
    os.environ[THREAD_LIMIT_ENV] = str(BLAS_THREADS)

try:  # pragma: no cover - depends on the machine
    from sksparse.cholmod import CholmodNotPositiveDefiniteError, analyze
    HAVE_CHOLMOD = True
except Exception:  # ImportError, or a broken shared library
    HAVE_CHOLMOD = False

__all__ = ["SPDFactor", "factor_spd", "HAVE_CHOLMOD", "backend", "BLAS_THREADS", "limit_cholmod_blas", "cap_cholmod_threads",
           "BACKENDS", "SPARSE_ENV", "BLAS_ENV", "THREAD_LIMIT_ENV", "check_environment"]

#: the environment variable that chooses the factorisation, and the values it takes
SPARSE_ENV = "DCONE_SPARSE"
BACKENDS = ("auto", "cholmod", "superlu")


def limit_cholmod_blas(threads: int | None = None) -> list[str]:
    """Set the thread count of CHOLMOD's OpenMP runtime and of the BLAS libraries it
    loads (every BLAS in the process but the copies numpy and scipy ship) to
    ``threads`` (default :data:`BLAS_THREADS`); returns the libraries set.  Done once
    (:func:`cap_cholmod_threads`)."""
    from threadpoolctl import ThreadpoolController
    n = BLAS_THREADS if threads is None else int(threads)
    done = []
    for lib in ThreadpoolController().lib_controllers:
        path = lib.filepath or ""
        if lib.user_api not in ("blas", "openmp") or "numpy" in path or "scipy" in path:
            continue
        lib.set_num_threads(n)
        done.append(path)
    log.debug("CHOLMOD's OpenMP and BLAS limited to %d thread(s): %s", n, ", ".join(done) or "none found")
    return done


def cap_cholmod_threads() -> None:
    """Set CHOLMOD's libraries to :data:`BLAS_THREADS` threads (:func:`limit_cholmod_blas`),
    once per process: at the first factorisation, and before that by every context that
    limits the threads and restores them when it ends (:func:`lattice.cli.command`,
    :class:`lattice.resources.one_thread`), so that the counts it restores are the capped
    ones.  A cap first set inside such a context was undone at its end: CHOLMOD's
    OpenBLAS went back to two threads for the rest of the process (a command run in the
    same process as later solves, the tests: other bits, and slower)."""
    global _limited
    if not _limited and BLAS_THREADS > 0 and HAVE_CHOLMOD:
        limit_cholmod_blas()
        _limited = True


def backend() -> str:
    """The factorisation in use: "cholmod" or "superlu" (``$DCONE_SPARSE``, default auto:
    CHOLMOD where it is installed).  An unknown value, or ``cholmod`` without CHOLMOD,
    raises :class:`lattice.scene.OptionError` naming the variable and the value."""
    want = os.environ.get(SPARSE_ENV, "auto").strip().lower() or "auto"
    if want not in BACKENDS:
        raise OptionError(f"{SPARSE_ENV}={os.environ.get(SPARSE_ENV)!r}: choose one of {', '.join(BACKENDS)}")
    if want == "cholmod" and not HAVE_CHOLMOD:
        raise OptionError(f"{SPARSE_ENV}=cholmod, but CHOLMOD (scikit-sparse) is not installed: "
                          f"pip install '.[fast]', or leave {SPARSE_ENV} unset for SuperLU")
    return "cholmod" if HAVE_CHOLMOD and want != "superlu" else "superlu"


def check_environment() -> None:
    """Refuse, by name and value, a ``DCONE_SPARSE`` or ``DCONE_BLAS_THREADS`` the
    factorisation cannot take, or a ``DCONE_ASSEMBLY_THREADS`` the Hessian assembly
    cannot (:func:`lattice.resources.assembly_threads`), with
    :class:`lattice.scene.OptionError`; every command calls it before any work
    (:func:`lattice.cli.run_main`)."""
    from .resources import assembly_threads
    assembly_threads()
    if _BAD_BLAS_THREADS is not None:
        raise OptionError(f"{BLAS_ENV}={_BAD_BLAS_THREADS!r}: give a whole number of threads >= 0 "
                          f"(0 leaves the libraries' own counts)")
    backend()


class SPDFactor:
    """A factor of H + shift·I: call it on a vector to solve."""

    def __init__(self, solve, shift):
        self._solve, self.shift = solve, shift

    def __call__(self, b):
        return self._solve(b)


_symbolic: dict = {}


def factor_spd(H: sp.csr_matrix, shift: float = 0.0) -> SPDFactor | None:
    """Factor H + shift·I (H symmetric); None when it is not positive definite.

    With CHOLMOD the factor is valid until the next call on the same pattern."""
    H = sp.csr_matrix(H)
    # a symmetric CSR matrix is its own CSC transpose: no conversion needed
    H = sp.csc_matrix((H.data, H.indices, H.indptr), shape=H.shape)
    if backend() == "cholmod":
        cap_cholmod_threads()
        key = (H.shape[0], H.nnz, H.indices.ctypes.data)
        hit = _symbolic.get(key)
        if hit is None:
            # supernodal: an LLᵀ that raises on a non-positive pivot.  Left to choose,
            # CHOLMOD takes a simplicial LDLᵀ for a very sparse factor (a sheet of a
            # few hundred nodes), which factors an indefinite matrix without a word
            f = analyze(H, ordering_method="nesdis", mode="supernodal")
            _symbolic.clear()
            # holding the indices keeps their address from being reused by another pattern
            _symbolic[key] = (f, H.indices)
        else:
            f = hit[0]
        try:
            f.cholesky_inplace(H, beta=shift)
        except CholmodNotPositiveDefiniteError:
            return None
        return SPDFactor(f.solve_A, shift)
    A = H + shift * sp.identity(H.shape[0], format="csc") if shift else H
    try:
        lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:  # exactly singular
        return None
    if not np.array_equal(lu.perm_r, lu.perm_c) or np.any(lu.U.diagonal() <= 0):
        return None
    return SPDFactor(lu.solve, shift)
