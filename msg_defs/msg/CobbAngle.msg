# One Cobb angle of a spinal curve.

string PLANE_CORONAL="coronal"     # frontal plane (scoliosis)
string PLANE_SAGITTAL="sagittal"   # sagittal plane (kyphosis / lordosis)

# Cobb angle in radians (>= 0): the angle between the superior endplate of the superior end vertebra and the
# inferior endplate of the inferior end vertebra, projected onto plane.
float64 angle

# Labels of the end vertebrae (C1..C7, T1..T12, L1..L5, S1).
string superior_end_vertebra
string inferior_end_vertebra

# PLANE_CORONAL or PLANE_SAGITTAL.
string plane
