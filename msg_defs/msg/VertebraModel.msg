# One vertebra: its pose, scale, shape and landmarks (and optionally its surface mesh).
#
# Frames and units (REP-103): everything in metres and unit quaternions.
# The vertebra's local frame (paper Eq. 6-8) has its origin at the vertebral body centre
# VBC = (superior endplate centre + inferior endplate centre) / 2, X anterior, Y patient left, Z cranial.
# A local point x maps to the world frame header.frame_id as  X = R(pose.orientation) * (scale * x) + pose.position.

# header.frame_id: the common world frame of the X-ray system (default "xray_world", DICOM patient LPS:
# x -> patient left, y -> posterior, z -> superior). header.stamp: stamp of the X-ray pair the model belongs to
# (zero for models not tied to an acquisition, e.g. initial models from a file).
std_msgs/Header header

# Vertebra label: one of C1..C7, T1..T12, L1..L5, S1.
string label

# Local vertebra frame -> header.frame_id. position in metres, orientation a unit quaternion (x, y, z, w).
geometry_msgs/Pose pose

# Uniform scale of the local frame (unitless, 1.0 = none), applied before the pose (see above).
float64 scale

# Coefficients of the statistical shape model (unitless; empty = the mean shape).
float64[] shape_coefficients

# Indices into landmarks[].
uint8 LANDMARK_LEFT_PEDICLE=0
uint8 LANDMARK_RIGHT_PEDICLE=1
uint8 LANDMARK_SUPERIOR_ENDPLATE=2
uint8 LANDMARK_INFERIOR_ENDPLATE=3

# The four anatomical landmarks in header.frame_id, metres, in this order: left pedicle centre, right pedicle
# centre, superior endplate centre, inferior endplate centre (pose and scale already applied).
geometry_msgs/Point[4] landmarks

# True when mesh holds the vertebra's surface; false (and mesh empty) otherwise.
bool has_mesh

# Outer (periosteal) surface of the vertebra in its LOCAL frame, metres, before scale and pose are applied;
# triangles wind counter-clockwise seen from outside (outward right-hand normals).
shape_msgs/Mesh mesh
