import sys, math
import numpy as np
from stable_baselines3 import PPO
from demo_rl.finetune.vec import env_class
from demo_rl.drivers import HeuristicCarDriver
from demo_rl.pretrain.dagger import expert_config
model = PPO.load(sys.argv[1]); seed=int(sys.argv[2]); steps=int(sys.argv[3]); every=int(sys.argv[4])
from demo_rl.maps.generator import generate_map
m=generate_map(seed,1.0,"car",None) if len(sys.argv)<6 else sys.argv[5]
env = env_class("car")(map=m)
obs,_=env.reset(seed=seed)
drv=HeuristicCarDriver(expert_config("car")); drv.reset(env)
for t in range(steps):
    a,_=model.predict(obs, deterministic=True); e=drv.act(obs, env); st=env.vehicle_state()
    if t%every==0: print(t, f"x {st['x']:.1f} y {st['y']:.1f} h {math.degrees(st['heading']):.0f} vf {st['v_forward']:.2f} a {np.round(a,2)} exp {np.round(e,2)} cp0 {obs[0:2].round(2)} lf {obs[10:19].round(1)} b {obs[19:22].round(1)}")
    obs,r,term,trunc,info=env.step(a)
    if term or trunc: print('end',t,info['success']); break
