import torch

from hsi.vision.config import ModelConfig
from hsi.vision.model import build_model, count_parameters, fuse_batchnorm


def test_output_shape_of_shipped_and_plain_variants():
    for cfg in (ModelConfig(), ModelConfig.squeezenet11(input_size=96)):
        m = build_model(cfg).eval()
        y = m(torch.rand(3, 1, cfg.input_size, cfg.input_size))
        assert y.shape == (3, 7)


def test_plain_squeezenet11_has_the_published_parameter_count():
    # torchvision's squeezenet1_1 (3 channels, 1000 classes) has 1,235,496 parameters; one input
    # channel removes 2*9*64 weights, seven classes leave 512*7+7 of the 512*1000+1000 head.
    expected = 1_235_496 - 2 * 9 * 64 - (512 * 1000 + 1000) + (512 * 7 + 7)
    assert count_parameters(build_model(ModelConfig.squeezenet11())) == expected


def test_batchnorm_fusion_keeps_the_outputs():
    torch.manual_seed(0)
    m = build_model(ModelConfig()).train()
    with torch.no_grad():  # give the BatchNorms non-trivial running statistics
        for _ in range(3):
            m(torch.rand(8, 1, 80, 80))
    m.eval()
    x = torch.rand(2, 1, 80, 80)
    with torch.no_grad():
        before = m(x)
        after = fuse_batchnorm(m)(x)
    assert torch.allclose(before, after, atol=1e-4)
    assert not any(isinstance(mod, torch.nn.BatchNorm2d) for mod in m.modules())
