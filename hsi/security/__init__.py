"""The secure deployment profile: a testbed's keys (`keys`), the hub's access control derived
from the key space (`acl`), and the mutual-TLS zenoh configuration of each role (`zenoh`)."""
