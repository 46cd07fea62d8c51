# Result of the 2D/3D registration of one vertebra.

uint8 STATUS_OK=0              # converged, confidence acceptable
uint8 STATUS_LOW_CONFIDENCE=1  # a result, but its confidence is below the configured threshold
uint8 STATUS_FAILED=2          # no usable result (fitted repeats initial)
uint8 STATUS_SKIPPED=3         # not attempted (e.g. missing patch or view); fitted repeats initial

# header.stamp: stamp of the X-ray pair; header.frame_id: the world frame of fitted and initial.
std_msgs/Header header

# Vertebra label: one of C1..C7, T1..T12, L1..L5, S1.
string label

# One of the STATUS_* constants.
uint8 status

# Human-readable explanation (empty when status is STATUS_OK).
string message

# The fitted model (pose, scale, shape coefficients, landmarks) in header.frame_id.
VertebraModel fitted

# The initial model the registration started from.
VertebraModel initial

# Similarity of the fitted model per view (same length as view_names; higher is better; unitless).
string[] view_names
float64[] similarity_per_view

# Similarity metric used: "SSD", "NCC", "NGI", "NCC_GRAD" or "NMI".
string metric

# Confidence in [0, 1] (1 = certain).
float64 confidence

# Number of cost function evaluations (rendered candidate poses).
uint32 evaluations

# Wall-clock duration of the registration, seconds.
float64 duration
