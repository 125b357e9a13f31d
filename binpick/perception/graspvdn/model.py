"""GraspVDN: a ResNet18 backbone, three stride-2 deconvolutions, and two 1x1 heads (heatmap, scalarmap).

The shape follows Simple Baselines (a ResNet, `_deconv` stacking ConvTranspose2d + BN + ReLU, 1x1 heads).
Written here because no pretrained weights can be fetched; `base_width` scales every ResNet stage so a
model that trains on a CPU keeps the architecture.
"""

from __future__ import annotations

import torch
from pydantic import BaseModel, ConfigDict, Field, model_validator
from torch import nn

MODALITY_CHANNELS = {"rgb": 3, "depth": 1, "rgbd": 4}
RESNET18_BLOCKS = (2, 2, 2, 2)
BACKBONE_STRIDE = 32


class ModelConfig(BaseModel):
    """The network's shape. Stored in every checkpoint, so weights always load into the model they fit."""

    model_config = ConfigDict(extra="forbid")

    modality: str = Field("rgbd", description="Input: rgb, depth or rgbd.")
    input_hw: tuple[int, int] = Field((224, 288), description="Network input (rows, cols); images are resized.")
    base_width: int = Field(32, ge=8, description="Channels of the first ResNet stage; 64 is the standard ResNet18.")
    deconv_width: int = Field(64, ge=8, description="Channels of each deconvolution; Simple Baselines uses 256.")
    deconv_layers: int = Field(3, ge=1, le=4, description="Stride-2 deconvolutions; 3 gives lambda = 0.25.")

    @model_validator(mode="after")
    def _check(self) -> ModelConfig:
        if self.modality not in MODALITY_CHANNELS:
            raise ValueError(f"modality must be one of {', '.join(MODALITY_CHANNELS)}, not '{self.modality}'")
        if any(s % BACKBONE_STRIDE for s in self.input_hw):
            raise ValueError(f"input_hw {self.input_hw} must be multiples of {BACKBONE_STRIDE}")
        return self

    @property
    def shrink(self) -> float:
        """lambda in Eq. 5: output map size over input size."""
        return 2.0**self.deconv_layers / BACKBONE_STRIDE

    @property
    def output_hw(self) -> tuple[int, int]:
        return tuple(int(round(s * self.shrink)) for s in self.input_hw)


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.relu = nn.ReLU(inplace=True)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))

    def forward(self, x):
        skip = x if self.down is None else self.down(x)
        y = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(y)) + skip)


class GraspVDN(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        w = cfg.base_width
        self.stem = nn.Sequential(
            nn.Conv2d(MODALITY_CHANNELS[cfg.modality], w, 7, 2, 3, bias=False),
            nn.BatchNorm2d(w),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        stages, cin = [], w
        for i, blocks in enumerate(RESNET18_BLOCKS):
            cout = w * 2**i
            stages += [BasicBlock(cin if b == 0 else cout, cout, 2 if (b == 0 and i > 0) else 1) for b in range(blocks)]
            cin = cout
        self.backbone = nn.Sequential(*stages)
        self.deconv = self._deconv(cin, cfg.deconv_width, cfg.deconv_layers)
        self.heat_head = nn.Conv2d(cfg.deconv_width, 1, 1)
        self.vector_head = nn.Conv2d(cfg.deconv_width, 2, 1)
        self._init()

    @staticmethod
    def _deconv(cin: int, width: int, n: int) -> nn.Sequential:
        layers = []
        for i in range(n):
            layers += [
                nn.ConvTranspose2d(cin if i == 0 else width, width, 4, 2, 1, bias=False),
                nn.BatchNorm2d(width),
                nn.ReLU(inplace=True),
            ]
        return nn.Sequential(*layers)

    def _init(self) -> None:
        for m in self.modules():
            if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        for head in (self.heat_head, self.vector_head):
            nn.init.normal_(head.weight, std=0.001)
            nn.init.zeros_(head.bias)
        nn.init.constant_(self.heat_head.bias, -4.0)  # start near an empty heatmap, as most pixels are

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, C, H, W) -> heatmap (B, 1, h, w) in [0, 1] and scalarmap (B, 2, h, w) in [-1, 1]."""
        y = self.deconv(self.backbone(self.stem(x)))
        return torch.sigmoid(self.heat_head(y)), torch.tanh(self.vector_head(y))
