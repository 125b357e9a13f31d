"""GraspVDN (DOI 10.1007/s40747-021-00459-x): the network, its labels and inputs, decoding, training, the proposer;
its config (config.py) registers it without loading torch."""
