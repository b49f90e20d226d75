"""The gmsh sources of the sheet meshes (``meshes.hexagon``): kept at the top of the
project beside the meshes they make, and installed as a package of their own so an
installed ``dcone_fem`` finds them.  Generated meshes go to the user's cache directory
(:func:`dcone_fem.mesh.default_cache_dir`), never here."""
