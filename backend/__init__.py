"""The command centre's backend: the API, the field supervisor, the queue and the worker."""
