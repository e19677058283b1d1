"""Virtual laboratory (issue 14): direct shear box with a servo-controlled lid, Mohr-Coulomb fit (docs/lab.md)."""

from .servo import DrivenTool, ServoDrive, StartDrive
from .shear_box import ShearBox, ShearResult, shear_test, shear_tests
from .mohr_coulomb import MohrCoulombFit, fit_mohr_coulomb

__all__ = ["DrivenTool", "ServoDrive", "StartDrive", "ShearBox", "ShearResult", "shear_test",
           "shear_tests", "MohrCoulombFit", "fit_mohr_coulomb"]
