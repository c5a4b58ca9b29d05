"""Stage 3, the data: channels, data files and Gaia DR4 epoch astrometry.

The containers of :mod:`bayesmap.data.channels` are re-exported here.
"""

from bayesmap.data.channels import *
from bayesmap.data.channels import __all__ as __all__
