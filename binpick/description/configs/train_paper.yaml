# The paper's GraspVDN for a GPU: 384x384 input, 96x96 maps, full-width ResNet18, 256-channel deconvs,
# sigma 5, 200 epochs with LR drops at 160 and 180, batch 16 (Implementation details).
model:
  modality: rgbd
  input_hw: [384, 384]
  base_width: 64
  deconv_width: 256
  deconv_layers: 3
epochs: 200
batch_size: 16
lr: 0.001
lr_steps: [0.8, 0.9]
omega: 1.0
sigma_px: 5.0
max_rotation_rad: 3.1416
scale_range: [0.85, 1.15]
