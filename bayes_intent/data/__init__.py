"""Recordings, data-set folders and standard channel names."""

from bayes_intent.data import channels
from bayes_intent.data.dataset import load_dataset, read_manifest, save_dataset
from bayes_intent.data.recording import Recording, segments

__all__ = ["Recording", "channels", "load_dataset", "read_manifest", "save_dataset", "segments"]
