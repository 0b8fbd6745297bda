"""The family's native vector env, :class:`ShapeSortVectorEnv`, and :func:`make_vec`."""

from shapesort.vector.env import ShapeSortVectorEnv, make_vec

__all__ = ["ShapeSortVectorEnv", "make_vec"]
