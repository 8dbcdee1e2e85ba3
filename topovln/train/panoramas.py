"""The plan panoramas C_high's samples refer to, each stored once on disk (content-addressed).

A C_high sample holds three panoramas: ``o_curr`` (the agent's view, new at every sample) and
``o_prev`` / ``o_k`` (plan nodes k - 1 and k). Plan panoramas repeat across every sample of an
episode and, for map plans, across every episode over the map's nodes, so a sample stores them as
rows of this table (``o_prev_row``, ``o_k_row``) and each distinct panorama is written once: a
map node's once per run, a point goal's start and goal once per episode. The samples then take
about a third of the bytes of three inline panoramas; the run's records report both parts.

Rows are keyed by a 64-bit BLAKE2b digest of their stored bytes (uint8 RGB, float16 depth), so
the table needs no notion of houses, maps or episodes, and a row always holds what its key says:
rows written by a killed run, or used only by samples the reservoir has since dropped, stay valid
and are reused. Rows live in chunks of memory-mapped tensors under ``path``, grown as needed and
never rewritten; ``rows.json`` (written atomically by every :meth:`PanoramaTable.add`, which
callers run before the samples that use the new rows reach the buffer) counts the valid ones.

Example:
    >>> table = PanoramaTable(run_dir / "buffer" / "panoramas")
    >>> rows = table.add(TensorDict(rgb=rgb_uint8, depth=depth_f16, batch_size=[n]))
    >>> table.get(rows)["rgb"].shape  # [n, H, W, 3], uint8
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import torch
from tensordict import TensorDict, TensorDictBase

from topovln.io import atomic_path

ROWS_FILE = "rows.json"
FIELDS = ("rgb", "depth")


class PanoramaTable:
    """Distinct compact panoramas (``rgb`` uint8 [H, W, 3], ``depth`` float16 [H, W, 1]) on
    disk under ``path``, opened with the rows an earlier run left there.

    ``chunk_rows``: rows per memory-mapped chunk (a new chunk is allocated when one fills).
    """

    def __init__(self, path: str | Path, chunk_rows: int = 1024):
        if chunk_rows < 1:
            raise ValueError(f"PanoramaTable: chunk_rows={chunk_rows} must be >= 1")
        self.path = Path(path)
        self.chunk_rows = chunk_rows
        self._chunks: list[TensorDict] = []
        self._row_of: dict[int, int] = {}
        self._len = 0
        meta = self.path / ROWS_FILE
        if meta.exists():
            self._open(meta)

    def _open(self, meta: Path) -> None:
        try:
            info = json.loads(meta.read_text())
            rows, chunk_rows = int(info["rows"]), int(info["chunk_rows"])
        except (ValueError, KeyError, TypeError) as e:
            raise ValueError(f"{meta}: not a panorama table's row count ({e})") from None
        self.chunk_rows = chunk_rows
        n_chunks = -(-rows // chunk_rows)
        for c in range(n_chunks):
            folder = self._chunk_dir(c)
            if not folder.is_dir():
                raise ValueError(f"{meta}: counts {rows} rows but chunk {folder} is missing")
            self._chunks.append(TensorDict.load_memmap(folder))
        if self._chunks:
            digests = torch.cat([chunk["key"] for chunk in self._chunks])[:rows]
            self._row_of = {d: i for i, d in enumerate(digests.tolist())}
        self._len = rows

    def __len__(self) -> int:
        return self._len

    @property
    def row_bytes(self) -> int:
        """Bytes one row takes on disk (0 while the table is empty)."""
        if not self._chunks:
            return 0
        return int(self._chunks[0][:1].bytes())

    def add(self, panos: TensorDictBase) -> torch.Tensor:
        """The row (int64 [N]) of each of ``panos`` [N], writing the ones not stored yet."""
        missing = [f for f in FIELDS if f not in panos.keys()]
        if missing or panos.batch_dims != 1:
            raise ValueError(
                f"PanoramaTable.add: expected a TensorDict [N] with {FIELDS}, got batch size "
                f"{tuple(panos.batch_size)} and keys {sorted(panos.keys())}"
            )
        rows = torch.empty(len(panos), dtype=torch.int64)
        new: list[int] = []
        new_digests: list[int] = []
        for i, digest in enumerate(_digests(panos)):
            row = self._row_of.get(digest)
            if row is None:
                row = self._row_of[digest] = self._len + len(new)
                new.append(i)
                new_digests.append(digest)
            rows[i] = row
        if new:
            self._write(panos[torch.tensor(new)], torch.tensor(new_digests, dtype=torch.int64))
        return rows

    def _write(self, panos: TensorDictBase, digests: torch.Tensor) -> None:
        done, n = 0, len(panos)
        while done < n:  # one contiguous run of rows per chunk
            chunk, at = divmod(self._len + done, self.chunk_rows)
            if chunk == len(self._chunks):
                self._chunks.append(self._new_chunk(chunk, panos[0]))
            part = slice(done, done + min(n - done, self.chunk_rows - at))
            rows = panos[part]
            self._chunks[chunk][at : at + len(rows)] = TensorDict(
                rgb=rows["rgb"], depth=rows["depth"], key=digests[part], batch_size=[len(rows)]
            )
            done += len(rows)
        self._len += n
        with atomic_path(self.path / ROWS_FILE) as tmp:
            tmp.write_text(json.dumps({"rows": self._len, "chunk_rows": self.chunk_rows}))

    def _chunk_dir(self, chunk: int) -> Path:
        return self.path / f"chunk-{chunk:05d}"

    def _new_chunk(self, chunk: int, like: TensorDictBase) -> TensorDict:
        n = self.chunk_rows
        template = TensorDict(
            rgb=like["rgb"].expand(n, *like["rgb"].shape),
            depth=like["depth"].expand(n, *like["depth"].shape),
            key=torch.zeros((), dtype=torch.int64).expand(n),
            batch_size=[n],
        )
        return template.memmap_like(self._chunk_dir(chunk), existsok=True)

    def get(self, rows: torch.Tensor) -> TensorDict:
        """``rgb`` and ``depth`` of ``rows`` (int64, any shape)."""
        if rows.numel() and (int(rows.min()) < 0 or int(rows.max()) >= self._len):
            raise IndexError(
                f"PanoramaTable {self.path}: rows {int(rows.min())}..{int(rows.max())} asked, "
                f"the table holds {self._len}"
            )
        flat = rows.reshape(-1)
        chunk, at = flat // self.chunk_rows, flat % self.chunk_rows
        like = self._chunks[0].select(*FIELDS) if self._chunks else TensorDict()
        out = TensorDict(
            {f: torch.empty(len(flat), *v.shape[1:], dtype=v.dtype) for f, v in like.items()},
            batch_size=[len(flat)],
        )
        for c in chunk.unique().tolist():
            sel = chunk == c
            out[sel] = self._chunks[c].select(*FIELDS)[at[sel]]
        return out.reshape(rows.shape)

    def resolve(self, samples: TensorDictBase) -> TensorDictBase:
        """``samples`` with ``o_prev`` and ``o_k`` looked up from their rows (the replay
        buffer's transform: what :func:`topovln.train.samples.sample_inputs` reads)."""
        return samples.clone(False).update(
            {"o_prev": self.get(samples["o_prev_row"]), "o_k": self.get(samples["o_k_row"])}
        )


def _digests(panos: TensorDictBase) -> list[int]:
    """A signed 64-bit BLAKE2b digest of each panorama's stored bytes."""
    rgb, depth = panos["rgb"].contiguous().numpy(), panos["depth"].contiguous().numpy()
    out = []
    for i in range(len(rgb)):
        h = hashlib.blake2b(rgb[i].tobytes(), digest_size=8)
        h.update(depth[i].tobytes())
        out.append(int.from_bytes(h.digest(), "little", signed=True))
    return out
