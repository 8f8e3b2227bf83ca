"""Deprecated: the courier domain was called `office` but serves every world. Use
`hdca_mj.suite.courier` (the domain: `errands`, `get_model_and_assets`), `.physics`
(`Physics`) and `.task` (`Errands`); `suite.load("courier", ...)`."""
import warnings

from hdca_mj.suite.courier import *  # noqa: F401,F403
from hdca_mj.suite.courier import __all__  # noqa: F401

warnings.warn("hdca_mj.suite.office is deprecated: use hdca_mj.suite.courier",
              DeprecationWarning, stacklevel=2)
