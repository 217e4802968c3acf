# dqn when the explorer or the value needs a guide, none otherwise (RSActor)
kind: auto
