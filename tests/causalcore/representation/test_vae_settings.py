"""``--vae``'s settings text: each field read as its own type, checked by VAEConfig, and written back the same."""

import pytest

from causalcore.representation.vae_training import VAEConfig, parse_vae_settings, vae_settings_text


def test_settings_are_read_as_their_fields_types_and_written_back():
    settings = parse_vae_settings(" size=64, downsample=max ,beta=0.25,steps=300,coord_conv=yes,background=False")
    assert settings == {"size": 64, "downsample": "max", "beta": 0.25, "steps": 300, "coord_conv": True, "background": False}
    assert [type(settings[k]) for k in ("size", "beta", "coord_conv")] == [int, float, bool]
    assert parse_vae_settings(vae_settings_text(settings)) == settings
    assert VAEConfig(**settings).size == 64 and parse_vae_settings("") == {}


@pytest.mark.parametrize("text, match", [
    ("size=64,size", "write FIELD=VALUE"),
    ("focus_columns=0.8", "unknown VAE setting 'focus_columns'"),  # a tuple: the flow's vae= argument sets it
    ("steps=1.5", "'1.5' is not an int"),
    ("coord_conv=maybe", "'maybe' is not a bool"),
    ("downsample=median", "median"),  # VAEConfig's own check
    ("contrast=2", "contrast"),  # only with background=True
])
def test_bad_settings_are_one_line_errors(text, match):
    with pytest.raises(ValueError, match=match):
        parse_vae_settings(text)


def test_the_keypoint_settings_are_read_and_checked():
    settings = parse_vae_settings("encoder=keypoints,keypoints=3,decoder=heatmap,heatmap_width=0.3,keypoint_motion=yes,appearance_beta=2")
    assert settings == {"encoder": "keypoints", "keypoints": 3, "decoder": "heatmap", "heatmap_width": 0.3, "keypoint_motion": True,
                        "appearance_beta": 2.0}  # fmt: skip
    assert type(settings["appearance_beta"]) is float and parse_vae_settings(vae_settings_text(settings)) == settings
    VAEConfig(**settings).check_study_frames()  # the study takes them
    with pytest.raises(ValueError, match="must exceed"):
        parse_vae_settings("encoder=keypoints,keypoints=8")  # 32 point latents, the default 30 latents in all
