"""Virtual laboratory (issue 14): direct shear box with a servo-controlled lid, triaxial prism with servo-controlled
confining walls, Mohr-Coulomb fits (docs/lab.md)."""

from .servo import DrivenTool, ServoDrive, StartDrive
from .shear_box import ShearBox, ShearResult, shear_test, shear_tests
from .triaxial import TriaxialPrism, TriaxialResult, triaxial_measures, triaxial_tests
from .mohr_coulomb import MohrCoulombFit, fit_mohr_coulomb, fit_mohr_coulomb_triaxial

__all__ = ["DrivenTool", "ServoDrive", "StartDrive", "ShearBox", "ShearResult", "shear_test",
           "shear_tests", "TriaxialPrism", "TriaxialResult", "triaxial_tests", "triaxial_measures",
           "MohrCoulombFit", "fit_mohr_coulomb", "fit_mohr_coulomb_triaxial"]
