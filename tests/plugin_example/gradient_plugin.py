"""A gradient-magnitude map located by the Schwartz score: a Config and features(gray)."""
from dataclasses import dataclass
import cv2
from groundmap.methods import SchwartzConfig, SchwartzMethod

@dataclass(frozen=True)
class GradientConfig(SchwartzConfig):
    sigma: float = 1.5   # smoothing (px) before the derivatives: a build-time field, the map's features

class Gradient(SchwartzMethod):
    name, description, Config = "example_gradient", "gradient-magnitude map; Schwartz score", GradientConfig

    def features(self, gray):
        g = cv2.GaussianBlur(gray, (0, 0), self.config.sigma)
        return cv2.magnitude(cv2.Sobel(g, cv2.CV_32F, 1, 0), cv2.Sobel(g, cv2.CV_32F, 0, 1))
