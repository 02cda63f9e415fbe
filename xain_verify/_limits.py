"""Caps on what a file or an option may ask for, checked before any allocation.

Every input is untrusted: a count, a size or a nesting depth read from a
file or the command line is compared with these limits before memory is
allocated or work is started, and a value over a limit is a one-line
:class:`~xain_verify.exceptions.InputError` (exit 2). The limits are far above
what the shipped pipeline uses (noted per limit), and low enough that the
worst accepted input runs in bounded memory on a laptop.
"""

from __future__ import annotations

from fractions import Fraction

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

#: A batch journal (`--resume`): one line per finished batch of a run.
MAX_JOURNAL_BYTES = 4 * 2**30
#: Episodes of one batch, the unit of work of `xain_verify.execute`.
MAX_BATCH_EPISODES = 10_000
#: Worker processes of the local executor (`--jobs`).
MAX_JOBS = 64
#: Steps of a K-step spec's unrolling (`check --horizon K`): the z3 query grows
#: linearly in K (a copy of the tree and one grid frame per step). Shipped: 4.
MAX_HORIZON = 16
# Project configuration (xain-verify.toml): spec paths, parameters, tree globs.
MAX_CONFIG_ENTRIES = 1_000
#: Files a command reads, refused before they are read when larger (each is read whole,
#: with this cap, by :func:`xain_verify._io.read_input`). Shipped sizes in brackets.
#: TOML files: specs, scenarios, schemas, configs (< 20 kB).
MAX_TOML_BYTES = 4 * 2**20
#: Check reports (a 100k-node tree's report is a few MB).
MAX_REPORT_BYTES = 512 * 2**20
#: Certificates (a few kB).
MAX_CERTIFICATE_BYTES = 16 * 2**20
#: Expert zips (crowdnav: about 1 MB).
MAX_EXPERT_BYTES = 256 * 2**20
#: scikit-learn model files `import` reads (.skops, or a pickle with --trust-pickle).
MAX_MODEL_BYTES = 256 * 2**20
#: Exported C headers and ONNX models read back by `verify-export` (a few MB).
MAX_EXPORT_BYTES = 256 * 2**20
#: Replay and evaluation record files read by `report` (a few MB), and files per folder.
MAX_RECORD_BYTES = 256 * 2**20
MAX_RECORD_FILES = 10_000

#: A schema file (crowdnav: 213 features, 10 actions, names under 20 characters).
MAX_SCHEMA_FEATURES = 100_000
MAX_SCHEMA_NAME_LENGTH = 200

#: Spec expressions: parsing, binding and evaluation are linear in the text, and every
#: exact number stays small (no 10**999999999 is ever built).
#: Longest expression, in characters.
MAX_EXPRESSION_LENGTH = 10_000
#: Deepest nesting: parentheses, ``not``, unary ``-``, calls, subscripts, and each
#: ``*`` or ``/`` of a product (sums and ``and``/``or`` chains are flat).
MAX_EXPRESSION_DEPTH = 40
#: Most digits in a number literal (any float32 value can be written exactly in 112).
MAX_NUMBER_DIGITS = 120
#: Constants are 0 or have a magnitude in ``[MIN_CONSTANT_MAGNITUDE, MAX_CONSTANT_MAGNITUDE]``:
#: beyond the float32 range (3.4e38 down to 1.4e-45) on both sides, so every comparison
#: with a feature can still be written.
MAX_CONSTANT_MAGNITUDE = Fraction(10) ** 40
MIN_CONSTANT_MAGNITUDE = Fraction(1, 10**50)
#: Most bits (numerator plus denominator) of any exact constant the binder derives,
#: including the coefficients that products and quotients of constants produce.
MAX_CONSTANT_BITS = 4096
#: Elements of one list parameter of a spec (shipped: 2).
MAX_LIST = 1024

#: Digits of one number in an exported C header read back (node ids stay far below 10**12).
MAX_EXPORT_DIGITS = 12
#: Envs one rollout steps side by side (each holds a world).
MAX_PARALLEL = 256
#: Wall-clock budget of one training run, in minutes (a year).
MAX_WALL_MINUTES = 525_600
#: `spec footprint`: the horizon in control steps and the safety margin (shipped: 10 and 0.05 m).
MAX_HORIZON_STEPS = 100
MAX_MARGIN_M = 1.0
