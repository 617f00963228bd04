import sys, numpy as np, torch
from stable_baselines3 import PPO
from demo_rl.envs.rollout import run_episode
from demo_rl.finetune.vec import env_class
from demo_rl.maps.generator import generate_map
torch.manual_seed(0)
model = PPO.load(sys.argv[1]); n=int(sys.argv[2]); det = sys.argv[3]=="det"
class A:
    def reset(self, env): pass
    def act(self, obs, env):
        a,_=model.predict(obs, deterministic=det); return np.asarray(a,dtype=np.float32)
ok=0; times=[]
for i in range(n):
    s=20_000_000+i; m=generate_map(s,1.0,"car",None)
    info=run_episode(A(), env_class("car")(map=m), s).info
    ok+=info["success"]; times.append(info["time_s"] if info["success"] else 150)
    print(i, info["success"], round(info["time_s"],2), info["collisions"], info["checkpoints_passed"], flush=True)
print("success", ok/n, "mean", np.mean(times))
