"""Renderer-independent shading logic, the Python twin of ``web/src/core/``.

The GLSL in ``shaders/`` is the only copy of the shading maths; these modules
only prepare what it reads: parameters and their defaults (:mod:`.params`),
the view-state encoding (:mod:`.viewstate`), the include resolver
(:mod:`.includes`), uniform values (:mod:`.uniforms`), tiers, LUTs and the
level-of-detail rule. Each behaves exactly like its TypeScript twin; both are
tested on the same vectors in ``tests/vectors/``.
"""
