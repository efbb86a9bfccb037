"""Download the silhouette dataset the paper trained on (Brenner Heintz, 2018).

Source: the public GitHub repository athena15/project_kojak, folder frames/silhouettes (640x576
greyscale JPEGs named <class>_<NNN>.jpg; the repository has no licence file). The full folder
holds ~2956 images; the copy under ../shared/datasets/silhouettes is 2515 of them.

    python scripts/download_dataset.py [--out DIR] [--branch master] [--timeout 20] [--limit N]

Then point the project at it: `export HSI_DATA=DIR` (default DIR: data/silhouettes, git-ignored).
Files already present are skipped, so an interrupted download can be resumed. Needs network
access to api.github.com and raw.githubusercontent.com (not available on the project's CI
machines). Standard library only.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

REPO = "athena15/project_kojak"
FOLDER = "frames/silhouettes"
PREFIXES = ("C_", "fist_", "L_", "okay_", "palm_", "peace_")


def _get(url: str, timeout: float, retries: int = 3) -> bytes:
    last: Exception | None = None
    for attempt in range(retries):
        try:
            req = urllib.request.Request(url, headers={"User-Agent": "hsi-download-dataset"})
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return r.read()
        except urllib.error.HTTPError as e:
            if e.code in (403, 404):  # rate limit or wrong path: retrying will not help
                raise
            last = e
        except (urllib.error.URLError, TimeoutError, OSError) as e:
            last = e
        time.sleep(1.5 * (attempt + 1))
    raise last if last else RuntimeError(url)


def list_files(branch: str, timeout: float) -> list[str]:
    """Paths of the dataset's images in the repository (git trees API: one request, no 1000 cap)."""
    url = f"https://api.github.com/repos/{REPO}/git/trees/{branch}?recursive=1"
    tree = json.loads(_get(url, timeout))
    if tree.get("truncated"):
        print("warning: GitHub truncated the file list; some images may be missing", file=sys.stderr)
    return sorted(
        e["path"] for e in tree.get("tree", [])
        if e.get("type") == "blob" and e["path"].startswith(FOLDER + "/")
        and e["path"].rsplit("/", 1)[-1].startswith(PREFIXES) and e["path"].lower().endswith(".jpg")
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Download the hand-silhouette dataset (athena15/project_kojak).")
    ap.add_argument("--out", type=Path, default=Path("data/silhouettes"), help="target folder")
    ap.add_argument("--branch", default="master", help="repository branch")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per HTTP request")
    ap.add_argument("--limit", type=int, default=None, help="download at most N images (for a quick check)")
    args = ap.parse_args(argv)
    try:
        paths = list_files(args.branch, args.timeout)
    except urllib.error.HTTPError as e:
        hint = " (GitHub API rate limit: try again later)" if e.code == 403 else ""
        print(f"error: listing {REPO}@{args.branch} failed: HTTP {e.code}{hint}", file=sys.stderr)
        return 1
    except (urllib.error.URLError, TimeoutError, OSError, ValueError) as e:
        print(f"error: cannot reach GitHub to list {REPO}: {e}", file=sys.stderr)
        return 1
    if not paths:
        print(f"error: no images found under {FOLDER} in {REPO}@{args.branch}", file=sys.stderr)
        return 1
    if args.limit is not None:
        paths = paths[: args.limit]
    args.out.mkdir(parents=True, exist_ok=True)
    failed = 0
    for i, p in enumerate(paths, 1):
        target = args.out / p.rsplit("/", 1)[-1]
        if target.is_file() and target.stat().st_size > 0:
            continue
        url = f"https://raw.githubusercontent.com/{REPO}/{args.branch}/{p}"
        try:
            data = _get(url, args.timeout)
        except (urllib.error.URLError, TimeoutError, OSError) as e:
            print(f"error: {url}: {e}", file=sys.stderr)
            failed += 1
            continue
        tmp = target.with_suffix(".part")
        tmp.write_bytes(data)
        tmp.replace(target)
        if i % 100 == 0 or i == len(paths):
            print(f"{i}/{len(paths)} images", file=sys.stderr)
    print(f"{len(paths) - failed} images in {args.out}; use: export HSI_DATA={args.out}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
