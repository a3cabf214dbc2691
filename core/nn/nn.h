// Umbrella header of the LaNE neural-network core (lane::nn): layers, Sequential, losses and
// heads, Adam/Polyak, serialization, augmentation. See docs/NN.md.
#pragma once

#include "core/nn/augment.h"
#include "core/nn/layers.h"
#include "core/nn/losses.h"
#include "core/nn/optim.h"
#include "core/nn/sequential.h"
#include "core/nn/serialize.h"
#include "core/nn/tensor.h"
