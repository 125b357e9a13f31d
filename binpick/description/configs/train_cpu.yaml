# GraspVDN sized for 2 CPU cores: 16 epochs of ~5000 images take about an hour (see README, "GraspVDN").
# The camera's 240x320 images are resized to 192x256; the maps are 48x64 (lambda = 0.25, Eq. 5).
# ResNet18 at half width (32 channels in the first stage) with 64-channel deconvolutions.
model:
  modality: rgbd
  input_hw: [192, 256]
  base_width: 32
  deconv_width: 64
  deconv_layers: 3
epochs: 16
batch_size: 16
lr: 0.001
lr_steps: [0.8, 0.9]   # the paper drops at 160/200 and 180/200
omega: 1.0
sigma_px: 2.0          # the paper's 5 px on a 96x96 map; objects here span ~2.5x fewer map pixels
max_rotation_rad: 3.1416
scale_range: [0.85, 1.15]
