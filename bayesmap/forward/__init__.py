"""Stage 2, the forward model: A(β) = W·B(β) and what the data can see.

``bm.forward.sinusoids``, ``bm.forward.projected_design`` and the other operators of
:mod:`bayesmap.forward.design` are re-exported here.
"""

from bayesmap.forward.design import *
from bayesmap.forward.design import __all__ as __all__
