"""Record an episode to a ``.npz`` file and replay it as a GIF or MP4 (``dwenv replay``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from dwenv.rendering.viewer import Frame, Viewer
from dwenv.shapes import Shape


class EpisodeRecorder:
    """Collects frames of episode ``b`` of a batched core state, step by step.

    Use with the ParallelEnv: ``rec.add(env.core_state)`` after ``reset`` and after each
    ``step``, then ``rec.save("episode.npz")``.
    """

    def __init__(self, config, b: int = 0):
        self.config = config
        self.b = b
        self._frames: dict[str, list[np.ndarray]] = {
            k: [] for k in ("t", "pos", "att", "goal", "dw_lin", "hovering", "arrived",
                            "collided", "done", "success")}
        # the jet hits as (i, j) pairs a step: an (N, N) matrix a step is 1 MB at N = 1000
        self._jet_pairs: list[np.ndarray] = []

    def add(self, state) -> None:
        b = self.b
        self._frames["t"].append(np.asarray(state.t[b]))
        self._frames["pos"].append(state.uav.pos[b].copy())
        self._frames["att"].append(state.uav.att[b].copy())
        self._frames["goal"].append(state.goal[b].copy())
        self._frames["dw_lin"].append(state.dw_lin[b].copy())
        self._jet_pairs.append(np.argwhere(state.in_jet[b]).astype(np.int32))
        for k in ("hovering", "arrived", "collided", "done", "success"):
            self._frames[k].append(np.asarray(getattr(state, k)[b]).copy())

    def __len__(self) -> int:
        return len(self._frames["t"])

    def save(self, path) -> Path:
        if not len(self):
            raise ValueError("nothing recorded: call add(state) after reset and each step")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "dt": self.config.dt,
            # one radius, or a mixed fleet's one per UAV
            "r_uav": (self.config.downwash_params.r_uav if self.config.body_radii is None
                      else self.config.body_radii.tolist()),
            "shape": self.config.shape, "r_alpha": self.config.r_alpha,
            "h_alpha": self.config.h_alpha, "scenario": self.config.scenario,
        }
        # jet_pairs (M, 3): (step, i, j) for each UAV j in UAV i's jet, by step
        steps = np.repeat(np.arange(len(self), dtype=np.int32),
                          [p.shape[0] for p in self._jet_pairs])
        pairs = np.concatenate(self._jet_pairs)
        np.savez_compressed(path, meta=json.dumps(meta),
                            jet_pairs=np.column_stack([steps, pairs]).astype(np.int32),
                            **{k: np.stack(v) for k, v in self._frames.items()})
        return path


# what every recording holds (EpisodeRecorder.save); newer ones add more
RECORDING_FIELDS = ("meta", "t", "pos", "att", "goal", "dw_lin")


def _load_recording(path):
    """The arrays of a recording, or a ValueError saying why ``path`` is none."""
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:  # not an .npz at all (numpy then speaks of pickles)
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else (
            "not an .npz archive of arrays")
        raise ValueError(f"file = {str(path)!r}: not a dwenv recording ({reason}); record "
                         "one with dwenv record") from None
    if not hasattr(data, "files"):  # a bare .npy array
        raise ValueError(f"file = {str(path)!r}: not a dwenv recording (one array, not an "
                         ".npz); record one with dwenv record")
    missing = [f for f in RECORDING_FIELDS if f not in data.files]
    if missing or ("jet_pairs" not in data.files and "in_jet" not in data.files):
        raise ValueError(f"file = {str(path)!r}: not a dwenv recording (it lacks "
                         f"{missing or ['jet_pairs']}); record one with dwenv record")
    return data


def replay(path, out, fps: int = 25, every: int = 4, trail: int = 150,
           size=(1280, 720), progress: bool = True) -> Path:
    """Render a recorded episode to ``out`` (``.gif`` with Pillow, ``.mp4`` with ffmpeg).

    Args:
        path: A ``.npz`` written by :meth:`EpisodeRecorder.save`.
        out: Output file; its suffix picks the format.
        fps: Frames per second of the video.
        every: Draw every ``every``-th recorded step.
        trail: Trail length, in recorded steps.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import animation
    from tqdm import tqdm

    if not Path(path).is_file():
        raise ValueError(f"file = {str(path)!r}: no such file; record one with dwenv record")
    out = Path(out)
    if out.suffix not in (".gif", ".mp4"):
        raise ValueError(f"out = {str(out)!r}: must end in .gif or .mp4")
    if every < 1:
        raise ValueError(f"every = {every!r}: must be an integer >= 1")
    if out.suffix == ".mp4" and not animation.FFMpegWriter.isAvailable():
        raise ValueError(f"out = {str(out)!r}: writing .mp4 needs ffmpeg on the PATH (e.g. "
                         "apt-get install ffmpeg); write a .gif instead")
    data = _load_recording(path)
    meta = json.loads(str(data["meta"]))
    shape = Shape(meta["shape"], meta["r_alpha"], meta["h_alpha"])
    viewer = Viewer(shape=shape, r_uav=meta["r_uav"], size=size)
    if out.suffix == ".mp4":
        writer = animation.FFMpegWriter(fps=fps)
    else:
        writer = animation.PillowWriter(fps=fps)
    out.parent.mkdir(parents=True, exist_ok=True)
    steps = range(0, len(data["t"]), every)
    if "jet_pairs" in data.files:  # (step, i, j) rows, by step
        pairs = data["jet_pairs"]
        bounds = np.searchsorted(pairs[:, 0], np.arange(len(data["t"]) + 1))

        def jets(k):
            return pairs[bounds[k]:bounds[k + 1], 1:]
    else:  # a recording from before the pairs: an (N, N) matrix a step

        def jets(k):
            return data["in_jet"][k]
    with writer.saving(viewer.fig, str(out), dpi=100):
        for k in tqdm(steps, desc="replay", disable=not progress):
            extra = {f: data[f][k] for f in ("hovering", "arrived", "collided")
                     if f in data.files}
            extra.update({f: bool(data[f][k]) for f in ("done", "success") if f in data.files})
            viewer.draw_frame(Frame(
                t=float(data["t"][k]), pos=data["pos"][k], att=data["att"][k],
                goal=data["goal"][k], dw_lin=data["dw_lin"][k], in_jet=jets(k),
                trail=data["pos"][max(0, k - trail):k + 1], **extra), render=False)
            writer.grab_frame()  # renders the figure: once a frame
    viewer.close()
    return out
