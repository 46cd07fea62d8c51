# The reconstructed spine of one biplanar X-ray pair and its clinical measures.
# Angles in radians; a measure that cannot be computed (vertebrae missing) is NaN.

# header.stamp: stamp of the X-ray pair; header.frame_id: the world frame of the vertebrae.
std_msgs/Header header

# Reconstructed vertebrae, cranial -> caudal, in header.frame_id (metres, quaternions).
VertebraModel[] vertebrae

# Cobb angles of the curves found (coronal and/or sagittal).
CobbAngle[] cobb_angles

# Thoracic kyphosis, sagittal Cobb angle T1 superior endplate to T12 inferior endplate, rad (NaN if not measurable).
float64 kyphosis_t1_t12

# Thoracic kyphosis, sagittal Cobb angle T4 superior endplate to T12 inferior endplate, rad (NaN if not measurable).
float64 kyphosis_t4_t12

# Lumbar lordosis, sagittal angle L1 superior endplate to S1 superior endplate (L5 inferior endplate when S1
# is not reconstructed), rad (NaN if not measurable).
float64 lordosis

# Axial rotation of each listed vertebra, rad: the rotation about the world's cranial axis (+z of the LPS
# world frame, right-hand rule, i.e. counter-clockwise seen from above) of the vertebra's anterior axis (local
# X) from the world's anterior direction (-y); axial_rotation[i] belongs to axial_rotation_labels[i].
string[] axial_rotation_labels
float64[] axial_rotation
