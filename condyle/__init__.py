"""condyle: knee condyle-contact kinematics and parameter studies."""

from condyle.geometry import Ellipse

__version__ = "0.1.0"

__all__ = ["Ellipse", "__version__"]
