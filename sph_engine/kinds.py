"""Particle kinds: the one place they are declared. Every particle array carries `kind` (int8).

FLUID particles move with the flow; WALL particles are the tank's dynamic boundary particles
(fixed, density evolved or set by mDBC); BODY particles belong to a body and move with its
rigid pose."""
FLUID, WALL, BODY = 0, 1, 2
KIND_NAMES = ("fluid", "wall", "body")


def kind_name(k) -> str:
    return KIND_NAMES[int(k)]
