"""Exposure (paper Sec. III-C): naturalistic PET density, proposals, sampling, IS estimates.

docs/exposure.md describes the method and where it departs from the paper.
"""
