backbone: mlp
mlp_layers: [256, 256]
