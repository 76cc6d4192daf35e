"""The PyBullet lunar simulator: terrain, assets, rover, camera, scenarios, env, datasets."""
