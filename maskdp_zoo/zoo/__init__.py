"""The zoo: training a domain's models on the same data, and the paper's comparison over them."""
