"""Section VI: the multiresolution partition, parti-game outcomes and minimax planning, and the
reference shortest path for metrics. (The step loop, POTF and cell merging are issue 7's rest.)"""

from .minimax import Outcomes, minimax_costs
from .optimal import shortest_path_length
from .partition import Partition

__all__ = ["Outcomes", "Partition", "minimax_costs", "shortest_path_length"]
