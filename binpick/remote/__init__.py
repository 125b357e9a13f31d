"""A grasp policy in another process or on another machine: the server (`serve`) and the cell's client.

    from binpick.remote import serve   # imports only numpy, pyzmq and msgpack

See binpick.remote.server.
"""


def __getattr__(name: str):
    if name == "serve":  # lazily: the package's other modules need the simulator stack
        from binpick.remote.server import serve

        return serve
    raise AttributeError(f"module 'binpick.remote' has no attribute {name!r}")
