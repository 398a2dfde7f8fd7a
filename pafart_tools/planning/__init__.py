"""Section VI: the multiresolution partition, parti-game outcomes and minimax planning, the
step loop with POTF and cell merging (``partigame``), and the reference shortest path for
metrics (``optimal``)."""

from .minimax import Outcomes, minimax_costs
from .optimal import shortest_path_length
from .partition import Partition

__all__ = ["Outcomes", "Partition", "minimax_costs", "shortest_path_length"]
