"""Write the 4-state chain as chain.npz (for ``mdp: file``): python examples/custom_mdp/make_npz.py [OUT]."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pglab_custom_mdp import chain  # noqa: E402 (the example's package, from this folder)

from pglab.mdp import save_npz  # noqa: E402 (after the path of the example's package)

if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent / "chain.npz")
    print(save_npz(chain(n_states=4), out))
