"""The Kinect: the renderer (pyrender, our single pass), the colour and depth models, textures and looks, frame files."""
