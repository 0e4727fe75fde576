"""trip_exp: a reproduction harness for McMahon et al., "Multi-Modal Trip Hazard Affordance
Detection On Construction Sites" (IEEE RA-L 2017)."""

__version__ = "0.1.0"
