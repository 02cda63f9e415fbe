"""Caps on what a file or an option may ask for, checked before any allocation.

Every input is untrusted: a count, a size or a nesting depth read from a
file or the command line is compared with these limits before memory is
allocated or work is started, and a value over a limit is a one-line
:class:`~xain_verify.exceptions.InputError` (exit 2). The limits are far above
what the shipped pipeline uses (noted per limit), and low enough that the
worst accepted input runs in bounded memory on a laptop.
"""

from __future__ import annotations

#: Nodes of a tree policy (shipped trees: a few thousand).
MAX_NODES = 500_000
#: Depth of a tree policy: the verifier's and the exports' work grows with depth times
#: nodes (a 500k-node chain is valid CART but unusable). Shipped trees are 20 deep;
#: `extract` caps CART at this depth.
MAX_DEPTH = 128
#: Tree files larger than this are rejected before they are read.
MAX_TREE_BYTES = 128 * 2**20

#: Episodes of one evaluation, per world and policy (`eval`, `table`; Table I uses 50).
MAX_EVAL_EPISODES = 10_000
#: Evaluation seeds: episode k of a run uses seed SEED + k (any integer this far).
MAX_EVAL_SEED = 2**62

#: Steps of one episode: a scenario's max_steps, `replay --steps` (shipped: 300-600).
MAX_EPISODE_STEPS = 100_000
#: What one scenario file may ask for (shipped: a few of each).
MAX_RANDOM_OBSTACLES = 200  # all random groups together
MAX_PEDESTRIANS = 100  # fixed routes and random groups together
MAX_OBSTACLES = 1_000  # fixed [[obstacles]]
MAX_WAYPOINTS = 50
MAX_EXTENT = 1_000.0  # m, the largest arena side and coordinate magnitude
#: Drawn worlds of one `simtest` search (each is at least one episode per property).
MAX_EXAMPLES = 100_000

#: Nesting of JSON arrays/objects in any file read (tree files, expert members).
#: Shipped files nest at most 6 deep.
MAX_JSON_DEPTH = 64

#: Seeds: numpy's and torch's generators take any value in this range.
MAX_SEED = 2**32 - 1

#: Environment steps of one training run (the crowdnav run uses 6 million at most).
MAX_TIMESTEPS = 10**9
#: Parallel environments of one training run or rollout (crowdnav: 8).
MAX_ENVS = 64
#: Episodes of one rollout, evaluation or extraction round (crowdnav: 100).
MAX_EPISODES = 100_000
#: Rounds of extraction or pretraining, epochs of a fit (crowdnav: 10).
MAX_ROUNDS = 1_000
#: Samples (states) of one extraction fit or one minibatch (crowdnav: 200,000).
MAX_SAMPLES = 10_000_000

#: Hidden layers of an expert network, units per layer and parameters in total
#: (crowdnav: 2 layers of 128, about 80k parameters for policy and value nets).
MAX_LAYERS = 8
MAX_LAYER_UNITS = 4096
MAX_NETWORK_PARAMETERS = 50_000_000
#: Observation features and actions of an expert (crowdnav: 1,155 and 6).
MAX_OBSERVATION_SIZE = 100_000
MAX_ACTIONS = 1_000

#: Decompressed size of one member of an expert zip, and members per zip.
MAX_ZIP_MEMBER_BYTES = 512 * 2**20
MAX_ZIP_MEMBERS = 16

#: Steps of a K-step spec's unrolling (`check --horizon K`): the z3 query grows
#: linearly in K (a copy of the tree and one grid frame per step). Shipped: 4.
MAX_HORIZON = 16
# Project configuration (xain-verify.toml): spec paths, parameters, tree globs.
MAX_CONFIG_ENTRIES = 1_000
