"""External-force estimation from joint torques: NDOB (paper sec. 3.2), momentum observer."""
