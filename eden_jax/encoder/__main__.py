"""``python -m eden_jax.encoder ...``: the sequential encoder pipeline's CLI, which lives in `eden_jax.encoder_cli`
(an app above the PPO layer; the encoder package itself is a library below it)."""

import sys

from eden_jax.encoder_cli import main

if __name__ == "__main__":
  sys.exit(main())
