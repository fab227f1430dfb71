"""Parameter paths of the design tools: :mod:`tillvib.paths` owns them (it sits below
the campaign, configuration and checkpoint modules, which spell paths too); this module
keeps the ``tillvib.design.paths`` names."""

from tillvib.paths import *  # noqa: F403
from tillvib.paths import __all__ as __all__
