# An X-ray patch around one vertebra in one view, translated into DRR-like images (the input of the
# 2D/3D registration of that vertebra).

# header.stamp: stamp of the source X-ray image; header.frame_id: the source image's frame_id.
std_msgs/Header header

# Vertebra the patch is centred on: one of C1..C7, T1..T12, L1..L5, S1.
string label

# Name of the view: "pa" (postero-anterior) or "lat" (lateral).
string view_name

# Translated DRR patch, encoding 32FC3 (float32, 3 channels, row-major, image[v, u, c]):
# channel 0 = the superior neighbour, 1 = this (middle) vertebra, 2 = the inferior neighbour.
# Values are DRR values (paper Eq. 2: cortical thickness + 0.1 x cancellous thickness, millimetres).
sensor_msgs/Image image

# 3x3 pixel transform A, row-major: homogeneous full-image pixels (u, v, 1) -> patch pixels.
# Pixel convention of sensor_msgs/CameraInfo: u right, v down, (0, 0) = centre of the top-left pixel.
# The patch's projection is A * camera_info.p.
float64[9] patch_transform

# Camera info of the full source X-ray image: p = 3x4 projection from the world frame (metres) to pixels.
sensor_msgs/CameraInfo camera_info

# Optional per-pixel uncertainty of image (32FC3 or 32FC1, same width/height, standard deviation in the units
# of image). Empty (width = height = 0, no data) when absent.
sensor_msgs/Image uncertainty

# Optional: the source X-ray patch itself, in the same crop (32FC1, the same width/height as image): the
# radiograph resampled through patch_transform, z-scored per patch, bone bright (the translator's input
# before its high-pass). The registration's second target (its parameter xray_weight). Empty when absent.
sensor_msgs/Image xray_patch
