"""evaluate_map: the quality of a saved nav2 map pair against a scene's ground truth."""

import argparse
import json
import sys

import numpy as np
from occgrid_ism.evaluation.metrics import map_quality, target_errors
from occgrid_ism.grid.cells import GridSpec
from occgrid_ism.grid.map_files import load_map
from occgrid_ism.sim.scene import load_scene

__all__ = ['main']


def main(argv=None):
    """Evaluate a saved map (nav2 YAML + PGM is trinary; use the probability .npy if given)."""
    parser = argparse.ArgumentParser(description='Map quality of a saved map against a scene.')
    parser.add_argument('map_yaml')
    parser.add_argument('scene')
    args = parser.parse_args(argv)
    meta, image = load_map(args.map_yaml)
    spec = GridSpec(meta['resolution'], image.shape[1], image.shape[0], meta['origin'][0],
                    meta['origin'][1])
    probability = np.where(image == 0, 1.0, np.where(image == 254, 0.0, 0.5))
    observed = image != 205
    scene = load_scene(args.scene)
    quality = map_quality(probability, observed, scene.occupancy(spec))
    quality['target_errors_m'] = target_errors(probability, spec, scene)
    json.dump(quality, sys.stdout, indent=2)
    print()
    return 0


if __name__ == '__main__':
    sys.exit(main())
