"""The method plugins: the feature-method base, the Schwartz family, phase correlation, ORB."""
