"""Scenes: the model (model.py), TOML parsing with checked keys (parse.py), writing back
(write.py), and the built-in scenes and meshes (scenes/, meshes/)."""
from .model import BodyConfig, RotorConfig, Scene, SceneError, wall_layers
from .parse import builtin_scenes, load_scene, parse_scene
from .write import describe, scene_to_dict, to_toml

__all__ = ["BodyConfig", "RotorConfig", "Scene", "SceneError", "builtin_scenes", "describe",
           "load_scene", "parse_scene", "scene_to_dict", "to_toml", "wall_layers"]
