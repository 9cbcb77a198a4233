# Temporary placeholder until the node-graph messages land. Unit: none.
uint8 value
