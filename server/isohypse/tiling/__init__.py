"""Tiling pipeline: a :class:`~isohypse.surface.Surface` into a 3D Tiles quadtree.

One module per topic:

- :mod:`.partition`: quadtree over the footprint, triangles by centroid,
  Morton order so every node is a contiguous range.
- :mod:`.simplify`: border-locked simplification of a node from its children.
- :mod:`.error`: measured vertical deviation of a node from full resolution.
- :mod:`.quantise`: the one integer grid shared by all tiles and levels.
- :mod:`.shading`: each level's smooth normals and steepest incident slopes
  over its whole mesh (``NORMAL``, ``_SLOPE``), alike on both sides of a border.
- :mod:`.encode`: vertex cache / fetch order, meshopt codecs and filters.
- :mod:`.glb`: GLB container (buffers[0] = BIN chunk, fallback buffer).
- :mod:`.tileset`: ``tileset.json`` with ``asset.extras.isohypse``.
"""

from .options import TilingOptions


def warm_up() -> None:
    """Compile, or load from numba's cache, the pipeline's kernels.

    Called before worker processes fork so that they inherit the machine code.
    """
    import numpy as np

    from .error import warm_up as error_warm_up
    from .partition import partition
    from .quantise import make_grid
    from .shading import level_shading

    error_warm_up()
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    for dtype in (np.int32, np.int64):  # the build's faces, and a coarse level's local ones
        f = np.array([[0, 1, 2]], dtype=dtype)
        partition(v, f, 16)
        level_shading(v, f, np.ones(3), 16, every_vertex=True)
    make_grid(v, 0.1, 0.001).quantise_all(v)
    make_grid(v, 0.1, 0.001).decode_all(v)


__all__ = ["TilingOptions", "warm_up"]
