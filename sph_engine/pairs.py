"""The pair loop a scheme runs: the pair-once loop where the scheme allows it (pair_once.py),
else the gather loop (interaction.py). Both take interaction.PairFields, CellList and prm and
write interaction.PairRates."""
from .interaction import Scheme, make_interaction
from .pair_once import make_pair_once


def make_pairs(scheme: Scheme):
    """interact(fields, cells, prm, out) for this scheme."""
    return make_pair_once(scheme) if scheme.pair_once else make_interaction(scheme)
