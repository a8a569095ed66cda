"""library: a designed fall per direction, picked at detection, the runtime that runs it, its evaluation over
every direction, and its deployment (a NAOqi module, a per-step servo table)."""
