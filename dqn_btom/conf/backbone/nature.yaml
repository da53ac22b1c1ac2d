backbone: nature
hidden: 256
