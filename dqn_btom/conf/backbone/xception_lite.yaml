backbone: xception_lite
width: 32
entry_blocks: 2
middle_blocks: 1
hidden: 256
