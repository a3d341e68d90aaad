"""Procedural textures: a narrow face gets the same kind of texture as a wide one."""

import numpy as np

from quadavoid.datasets.world import procedural_texture


def test_a_narrow_texture_varies_alike_across_and_along():
    # A pole's facet: 10 texels across, 300 along. Over the same 10 texels the grey levels must
    # vary about as much along the facet as across it; squeezing the noise's samples across
    # the narrow side drew streaks along it (ratio 1.6-4.7, median 3.5 over these seeds).
    ratios = []
    for seed in range(8):
        t = procedural_texture(10, 300, np.random.default_rng(seed)).astype(float)
        across = t.std(axis=1).mean()
        along = np.mean([t[i : i + 10].std(axis=0).mean() for i in range(0, 290, 10)])
        ratios.append(across / along)
    assert np.median(ratios) < 2.0
    wide = procedural_texture(300, 10, np.random.default_rng(0)).astype(float)
    assert wide.shape == (10, 300) and wide.std() > 20  # a texture, not a flat face
