"""Suite-wide settings.

The stored NLPs (:mod:`cagegrasp.optimize.nlp_store`) go to a folder of the
machine's temporary directory instead of the user's cache, for this process and
every command the tests start (unless ``CAGEGRASP_CACHE_DIR`` is already set).
"""

import os
import tempfile

os.environ.setdefault("CAGEGRASP_CACHE_DIR",
                      os.path.join(tempfile.gettempdir(), f"cagegrasp-test-cache-{os.getuid()}"))
