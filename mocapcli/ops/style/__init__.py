"""Learned style models: pose features, SGPLVM / PCA / GMM pose priors, style-based IK.

Grochow, Martin, Hertzmann & Popovic (2004), "Style-based inverse kinematics"; the models'
math is in ``docs/style.md``.
"""
