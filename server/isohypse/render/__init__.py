"""Headless server-side rendering of tilesets with the viewer's own shaders.

- :mod:`.context`: moderngl on an EGL standalone context (llvmpipe, or a GPU);
  the GLSL ES 3.00 sources compile unchanged, ``#version`` line included.
- :mod:`.meshopt`, :mod:`.glb`: tile GLBs, EXT_meshopt_compression through
  the pinned ``meshoptimizer`` package (its byte-exact paths only),
  KHR_mesh_quantization.
- :mod:`.tileset`, :mod:`.normals`: the tile tree, decoded tiles shared by
  all workers, smooth data-space normals as ``web/src/three/quantised.ts``.
- :mod:`.camera`, :mod:`.select`: the viewer's cameras and its tile choice
  (core's ``shading.levels`` rule, as 3d-tiles-renderer applies it).
- :mod:`.renderer`: one GL context drawing a :class:`~.renderer.Scene`, with
  uniforms from core's ``shading.uniforms``.
- :mod:`.pool`, :mod:`.service`, :mod:`.cache`: a queue of GL worker threads,
  request validation (size, view state), PNG cache on disk.

Used by ``isohypse render`` and ``GET /api/datasets/{id}/thumbnail.png``.
"""
