"""The secure deployment profile (``--secure DIR``): mutual TLS on every link and the hub's
access control by role. It sits on the transport (which knows nothing of it: the nodes open
secure sessions through `hsi.nodes.common`).

| module    | holds                                                                          |
|-----------|--------------------------------------------------------------------------------|
| `keys`    | a testbed's authority and one key per role; the role names (`FIXED_ROLES`, ``robot-<id>``) |
| `acl`     | what each role does on the key space, and the hub's zenoh access control from it |
| `tls`     | each role's zenoh config: mutual TLS, client mode, the hub's listener           |
| `hub`     | `SecureHub`: the router in a child process, its denials counted by role          |
| `router`  | that child process (``python -m hsi.security.router``)                          |
| `session` | opening the sessions: one per role in a process (`SecureNetwork`), one per process |
| `cli`     | ``hsi keys init|add|list``                                                       |
"""
