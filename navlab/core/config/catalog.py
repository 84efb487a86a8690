"""Every ini dataclass, in the order of the guide's Appendix E (for the templates and the docs)."""

from navlab.core.config.estimator import CovMatrixConfig, EstimatorConfig
from navlab.core.config.preproc import PreprocConfig
from navlab.core.config.simulator import (CmpsSimConfig, DepthmSimConfig, DVLSimConfig,
                                          IMUSimConfig, PosmSimConfig, SimulatorConfig)

__all__ = ["CONFIG_CLASSES"]

#: every ini dataclass, in the order of the guide's Appendix E
CONFIG_CLASSES = (SimulatorConfig, IMUSimConfig, PosmSimConfig, DepthmSimConfig, DVLSimConfig,
                  CmpsSimConfig, EstimatorConfig, CovMatrixConfig, PreprocConfig)
